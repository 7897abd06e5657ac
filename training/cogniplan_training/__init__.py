"""Training code for cogniplan's models (layout inpainting generator; later the policy)."""
