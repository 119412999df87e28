"""`lola-data doctor`: behavioural checks of every dataset (docs/doctor.md).

rules.py (the checks as data), inputs.py (what is read), numeric.py, episodes.py, language.py,
images.py (the checks), run.py (running them), report.py (table, JSON, frame-filter files).
"""

from lola_data.doctor.rules import RULES, load_rules
from lola_data.doctor.run import run_doctor

__all__ = ["RULES", "load_rules", "run_doctor"]
