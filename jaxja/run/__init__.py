"""Running training: the run loop with checkpoints and resume (`runner`), the run directory
(`rundir`, `checkpoints`), signals (`interrupts`), devices and processes (`devices`,
`distributed`), the compilation cache, TensorBoard, plots, sweeps, and reading a finished run
(`finished`, `experts`, `attention_viz`)."""
