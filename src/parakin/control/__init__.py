"""Closed-loop simulation: the plant's equations of motion and their integrator, the
computed-torque controller, and a controlled motion along a reference
(:func:`parakin.control.simulation.simulate`)."""
