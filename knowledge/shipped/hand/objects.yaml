# The test objects of Appendix E, Figure 13, and the training objects of Appendix D, Table I,
# standing on the grasp table (knowexec.world.objects builds their meshes; load: the pepper, kg).
object: bottle1
kind: rigid
mesh: bottle1
load: 0.0
---
object: bottle2
kind: rigid
mesh: bottle2
load: 0.0
---
object: jug
kind: rigid
mesh: jug
load: 0.0
---
object: rivella
kind: rigid
mesh: rivella
load: 0.0
---
object: milk
kind: rigid
mesh: milk
load: 0.0
---
object: spray
kind: rigid
mesh: spray
load: 0.0
---
object: cola_can
kind: rigid
mesh: cola_can
load: 0.0
---
object: food_box
kind: rigid
mesh: food_box
load: 0.0
---
object: box
kind: rigid
mesh: box
load: 0.0
---
object: cup
kind: rigid
mesh: cup
load: 0.0
