"""Demonstrations for behavioural cloning (paper §3.4, App. C.5).

- schema:   the demo file format (JSON Lines, versioned), reading and atomic writing
- demonstrator: the oracle demonstrator, human-like demos from the true house layout (not the `oracle` agent)
- generate: many oracle demos over a house folder, in worker processes
- importer: our demo files and EmbodiedQA-style records -> validated demos
- record:   a keyboard recorder for human demos in the terminal
- replay:   re-simulate demos in ExploreNav-v0 into a compressed, chunked dataset
- dataset:  DemoDataset, the lazy reader behavioural cloning streams windows from
- tools:    demo statistics and drawings

Submodules are imported on use; this package imports nothing heavy.
"""
