"""The autograder's parts (the command line and the orchestration are :mod:`mrenvs.apps.grade`).

- :mod:`mrenvs.apps.grading.imports`: what a submission may import, checked in its source and
  while it runs;
- :mod:`mrenvs.apps.grading.similarity`: how close its source is to the shipped expert's;
- :mod:`mrenvs.apps.grading.cases`: the shown, hidden and instructor's cases of an exercise;
- :mod:`mrenvs.apps.grading.feedback`: tracebacks in the student's own file, syntax errors;
- :mod:`mrenvs.apps.grading.results`: the report, the JSON schema, the CSV of a class;
- :mod:`mrenvs.apps.grading.plots`: the picture of a failing episode;
- :mod:`mrenvs.apps.grading.sandbox`: the submission's own locked-down process, and
  :mod:`mrenvs.apps.grading.child`, what runs in it; :mod:`mrenvs.apps.grading.wire`, the pipe's
  messages; :mod:`mrenvs.apps.grading.loading`, loading the file under the import guard.

None of these imports the experts: :mod:`mrenvs.apps.grade` hands them what they compare with.
"""
