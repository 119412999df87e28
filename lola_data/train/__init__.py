"""The slim LoLA trainer: config (dataclasses + YAML), layers, tiny and Qwen2.5-VL backbones,
SALR, the model (state transformer + flow-matching action expert), and the training loop."""
