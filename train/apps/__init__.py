"""Programs built on the engines and the reports: the paper's scenarios
(:mod:`.reproduce`, ``rcdpr-reproduce``), ``make demo`` (:mod:`.demo`) and flying the
payload from the keyboard (:mod:`.teleop`, ``rcdpr-teleop``)."""
