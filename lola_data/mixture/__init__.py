"""The mixture: specs as data, exact per-batch quotas, and the index -> anchor schedule."""

from lola_data.mixture.bind import BoundMixture, bind
from lola_data.mixture.schedule import Schedule
from lola_data.mixture.spec import MixtureSpec, SampleSpec, load_spec

__all__ = ["BoundMixture", "MixtureSpec", "SampleSpec", "Schedule", "bind", "load_spec"]
