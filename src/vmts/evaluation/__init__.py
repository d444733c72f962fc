"""Evaluation protocol, policy loading and playback."""
