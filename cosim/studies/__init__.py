"""Studies built on runs of scenarios: the experiments (compare, hysteresis), Monte Carlo ensembles,
design studies (tune), the design objective, paired statistics, published results run again."""
