"""rlcourse: the companion package of the deep reinforcement learning course.

Each module holds one idea of the book and is meant to be read top to bottom:

========================  ==================================================
``rlcourse.envs``         making, validating and seeding Gymnasium envs
``rlcourse.nets``         policy networks :math:`\\pi_\\phi(a \\mid s)`
``rlcourse.returns``      discounted returns :math:`R_t = r_t + \\gamma R_{t+1}`
``rlcourse.losses``       the policy-gradient losses
``rlcourse.evaluation``   the "solved" protocol shared by every learner
``rlcourse.reinforce``    REINFORCE: a ``Config`` and ``train(config)``
``rlcourse.checkpoints``  saving and safely loading trained policies
``rlcourse.plotting``     learning curves and animations (imports matplotlib)
``rlcourse.cli``          the ``rlcourse`` command line
========================  ==================================================

``import rlcourse`` is light: it imports neither torch nor matplotlib; each
submodule imports what it needs when it is imported.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
