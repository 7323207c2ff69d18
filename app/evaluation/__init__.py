"""Evaluation harnesses: accuracy runs behind `exemplar bench` and `exemplar tune`."""
