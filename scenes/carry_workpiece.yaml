# The paper's task: pick the square workpiece in front of the box, carry it in, place it.
#
# The product box of product_box.yaml at 40 x 40 cells, and the workpiece (0.10 x 0.10 m,
# 0.04 m thick) the carry arm exists to carry (paper, section 3.1). It lies on a
# bracket in front of the box (narrower than the part, left of where the upper arm
# swings), the margin (5 mm) and a little more above it, with its top face at the
# first goal; the cup picks it there, carries it over both front sides
# through the gap under the ceiling, places it 16 mm above the bottom and retreats out
# of the box. Pick and place points are cell centres: the cup stands in that cell while
# it touches the part, and the planner vouches for the cell's centre.
name: carry workpiece
plane:
  origin: [0.05, 0.10]
  size: [1.00, 0.90]
  rail: 0.0
grid: [40, 40]
obstacles:
  - name: outer front side
    rect: [0.35, 0.19, 0.40, 0.62]
    depth: [-0.30, 0.30]
    weight: 5.0
  - name: inner front side
    rect: [0.50, 0.19, 0.55, 0.58]
    depth: [-0.30, 0.30]
    weight: 4.0
  - name: back side
    rect: [1.00, 0.19, 1.05, 0.85]
    depth: [-0.30, 0.30]
    weight: 3.0
  - name: ceiling
    rect: [0.30, 0.85, 1.05, 1.00]
    depth: [-0.35, 0.35]
    weight: 2.0
  - name: bottom
    rect: [0.35, 0.10, 1.05, 0.19]
    depth: [-0.30, 0.30]
    weight: 1.0
  - name: bracket
    rect: [0.1575, 0.2303, 0.2175, 0.2453]
    depth: [-0.30, 0.30]
    weight: 1.0
start: [0.15, 0.40]
goal: [0.7875, 0.24625]
payload:
  name: workpiece
  box: [0.10, 0.10, 0.04]
task:
  - goal: [0.1875, 0.29125]
    then: pick
  - goal: [0.7875, 0.24625]
    then: place
  - goal: [0.1625, 0.60]

cost:
  method: paper
  C: auto
  combine: max
  empirical:
    rings: [8, 4, 2]
search:
  connectivity: 4
  heuristic_weight: 1.0
  arm_constraints: true
