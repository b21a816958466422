"""train: the trainer of SNet and DNet (``relief-train``). Imports torch."""
