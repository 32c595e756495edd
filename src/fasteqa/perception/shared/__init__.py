"""Helpers the perception backends share: the prompt templates and their placeholders
(``prompts``), the prompt sets (``prompt_sets``), working from captions (``captions``), image
encoding and hashing (``images``) and the per-step calls issued concurrently (``concurrent``).

Nothing here imports a backend folder except ``prompts``, which reads yes/no replies with the
lexical backend's ``lexicon``.
"""
