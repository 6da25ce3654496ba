"""What a run leaves behind: ``result.json`` and ``trace.jsonl`` writers, figures, animation.

The rule: outputs only read a finished run; nothing here changes a result.
"""
