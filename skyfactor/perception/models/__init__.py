"""Packaged weights of the learned sky segmenter (data only; see ``MODEL_CARD.md`` beside them)."""
