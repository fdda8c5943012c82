"""The controllers and their QP: the NMPC on SO(3) (:mod:`.nmpc`, section IV), the
Euler-angle convex MPC it is compared with (:mod:`.convex_mpc`, :mod:`.euler`), what both
share (:mod:`.base`: the interface, the registry, the input checks), the condensed QP and its
back-ends (:mod:`.qp`, :mod:`.daqp_c`) and the threads the solves run on (:mod:`.threads`).
"""
