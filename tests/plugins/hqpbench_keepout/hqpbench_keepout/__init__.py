"""hqpbench plugin: the keep_out task type and the qpsolvers backend."""
