"""The paper's reproduction (its figures and claims), built on the library, not inside it."""
