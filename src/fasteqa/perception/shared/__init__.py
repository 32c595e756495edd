"""Helpers the perception backends share: the prompt templates and their placeholders
(``prompts``), the prompt sets (``prompt_sets``), working from captions (``captions``), image
encoding and hashing (``images``), the per-step calls issued concurrently (``concurrent``), the
chooser's option helpers (``choices``) and the per-role call accounting (``usage``).

Nothing here imports a backend folder except ``prompts``, which reads yes/no replies with the
lexical backend's ``lexicon``.
"""
