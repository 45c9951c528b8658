"""Safety benchmarks (docs/faults.md): the long soak of the fault contract (`bench soak`) and the
unknown-object guard's acceptance and refusal rates (`bench unknown-object`)."""
