"""``lindelta compare`` and ``lindelta tune``: controllers side by side on
the same scenarios, with the same metrics, and gain tuning."""
