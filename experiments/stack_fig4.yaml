# Fig. 4 (c) of Kanoun et al. 2011: the inequality system {x >= 1, y >= 0} has priority
# over the equality x = 0. The optimal set is the part of the polytope closest to the line,
# {x = 1, y >= 0}; its minimal-norm point is (1, 0).
n: 2
min_norm: true
levels:
  - name: "x >= 1, y >= 0"
    C: [[-1, 0], [0, -1]]
    d: [-1, 0]
  - name: "x = 0"
    A: [[1, 0]]
    b: [0]
