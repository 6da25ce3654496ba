# Beyond the paper: the Fig. 4 base scenario at 80 m range and 30 % loss, the
# paper's MDCPP against the predicted variants (they must not be worse on average).
#   mdcpp study scenarios/beyond_lossy.yaml    -> runs/study-beyond-lossy/
name: beyond-lossy
base: paper_fig4_base.yaml
seed: 2024
trials: 100
baseline: MDCPP
set: [comm.range=80, "comm.loss={model: bernoulli, p: 0.3}"]
arms:
  - {label: MDCPP, algorithm: mdcpp}
  - {label: Predicted, algorithm: mdcpp, set: [algorithm.balance=predicted]}
  - {label: Predicted+trigger, algorithm: mdcpp,
     set: [algorithm.balance=predicted, algorithm.trigger=predicted]}
