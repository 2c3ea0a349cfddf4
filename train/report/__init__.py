"""Reports on policies and runs: seeded evaluation and its tables (:mod:`.evaluate`,
``rcdpr-eval``; also the evaluation during training), learning curves (:mod:`.curves`,
``rcdpr-curves``) and the plots of flights and episodes (:mod:`.plots`)."""
