"""Task-file schema: the safe YAML loader, the pydantic models, the semantic checks."""
