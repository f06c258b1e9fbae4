"""The Hyper-MORL trainer: warm-up with one policy, then Pareto-set learning of the hypernet."""
