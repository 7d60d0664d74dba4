# A scenario of the toy domain (tests/domain/toy_domain.py): a random walk on 0..10.
domain: toy
name: toy-walk
odd: odd.yaml
seed: 3
steps: 60
push_at: 20       # from this step on every walker drifts up (the deployment's perturbation)
properties:
  - P<=0.2 [ F<=10 "f2" ]
