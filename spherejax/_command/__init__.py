"""The command: its config file, outputs and the reproduction of the paper."""
