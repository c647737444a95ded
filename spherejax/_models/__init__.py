"""Models: the abstract contract, the rolling mechanics, one module per model, their stops."""
