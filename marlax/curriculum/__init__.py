"""Backward curriculum learning from demonstrations (BMRL, section 4.2): ``docs/curriculum.md``.

* :mod:`~marlax.curriculum.config`: the ``curriculum`` config section;
* :mod:`~marlax.curriculum.demos`: recording, saving and loading demonstrations;
* :mod:`~marlax.curriculum.backward`: the draws and the VecEnv start rule;
* :mod:`~marlax.curriculum.learner`: a learner trained under it (``build_learner``).
"""

from marlax.curriculum.config import CurriculumConfig

__all__ = ["CurriculumConfig"]
