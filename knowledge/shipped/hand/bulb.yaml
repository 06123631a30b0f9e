# The bulb of the bulb replacement (Appendix C, Section V-C): an E27 bulb in its socket on the
# table (knowexec.world.bulb, the bulb_socket scene). It starts one turn out (3.6 mm); the
# thread's resistance, 0.02 N m while it runs (plus a grease's 0.03 N m s/rad), rises after
# phi 0.8 to 0.15 N m at the seat: the last phase, where the first phase's two-fingertip grasp
# slips (Fig. 14).
object: bulb
kind: rigid
thread:
  start_turns: 1.0
  seat_torque: 0.15
  thread_damping: 0.03
