"""The classroom: ``calib-lab serve --class``. The lecturer leads, the class follows, the class is
the experiment.

- :mod:`.token`: the lecturer's token (constant-time comparison, never shown in full);
- :mod:`.roster`: who is connected, who follows; a rate limit;
- :mod:`.follow`: the lecturer's result rendered to every follower by one thread;
- :mod:`.experiment`: the class experiment's pooling (pure);
- :mod:`.identity`: a name claimed once per class, held by a code (hand-ins filed by a safe id);
- :mod:`.homework`: class homework, seeded by the class's secret, graded as
  ``calib-lab homework grade`` grades;
- :mod:`.class_lab`, :mod:`.classroom`: a browser's lab in a class, and the class;
- :mod:`.lecturer_panel`, :mod:`.student_panel`: the views.
"""

from .classroom import Classroom

__all__ = ["Classroom"]
