"""Few-shot prompts of the child programs and of fgen (ours, not CaP's)."""
