"""XV-15 tiltrotor model: aerodynamics, rotor, rigid-body dynamics, trim and the boundary-point problem."""
