"""The autograder's parts (the command line and the orchestration are :mod:`mrenvs.grade`).

- :mod:`mrenvs.grading.imports`: what a submission may import, checked in its source and
  while it runs;
- :mod:`mrenvs.grading.similarity`: how close its source is to the shipped expert's;
- :mod:`mrenvs.grading.cases`: the shown, hidden and instructor's cases of an exercise;
- :mod:`mrenvs.grading.feedback`: tracebacks in the student's own file, syntax errors;
- :mod:`mrenvs.grading.results`: the report, the JSON schema, the CSV of a class;
- :mod:`mrenvs.grading.plots`: the picture of a failing episode;
- :mod:`mrenvs.grading.sandbox`: the submission's own locked-down process, and
  :mod:`mrenvs.grading.child`, what runs in it; :mod:`mrenvs.grading.wire`, the pipe's
  messages; :mod:`mrenvs.grading.loading`, loading the file under the import guard.

None of these imports the experts: :mod:`mrenvs.grade` hands them what they compare with.
"""
