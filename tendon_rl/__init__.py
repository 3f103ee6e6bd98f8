"""tendon_rl: learning to control tendon-driven limbs with elastic tendons."""

__version__ = "0.1.0"
