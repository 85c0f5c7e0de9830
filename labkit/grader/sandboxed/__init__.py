"""The run inside the sandbox: steps 1–4 of one notebook, returning plain evidence (:mod:`.evidence`)."""
