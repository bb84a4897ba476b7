"""Learning agents, in four layers (lowest first): loading trained policies
(:mod:`agents.policies`), reporting the results (:mod:`agents.reporting`), evaluating
policies on the tasks (:mod:`agents.evaluation`) and training them (:mod:`agents.training`);
:mod:`agents.argparsing` is the command lines' shared parser."""
