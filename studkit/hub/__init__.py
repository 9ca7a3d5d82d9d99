"""The Hugging Face Hub: publish a dataset version, fetch one back, verify both against checksums.

Modules: `client` (HfApi, repo ids, errors as one line), `publish` (plan, upload, verify, tag),
`verify` (files against checksums.sha256, local and remote), `download` (snapshot into the
Hugging Face cache, verified before use), `catalogue` (well-known names). Everything goes through
`huggingface_hub`, imported lazily: it is only needed to publish or download.
"""
