# Fig. 3 of Kanoun et al. 2011: the line y = 0 (priority 1) and three inequalities
# y >= 1, y >= 1 - x (unit row), x <= 2 (priority 2) without common solutions. M = (0, 0)
# and P = (1, 0) are both at distance 1 from the inequalities' set, but M violates two rows
# and P one: the cascade keeps x in [1, 2], and the min-norm step returns P.
n: 2
levels:
  - name: "y = 0"
    A: [[0, 1]]
    b: [0]
  - name: "P2"
    C: [[0, -1], [-0.7071067811865476, -0.7071067811865476], [1, 0]]
    d: [-1, -0.7071067811865476, 2]
