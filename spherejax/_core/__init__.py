"""Core types, statuses and their messages, and input checks."""
