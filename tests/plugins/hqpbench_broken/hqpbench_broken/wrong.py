from hqpbench.hqp.backends.base import CascadeBackend


class NotATask:
    type_name = "not_a_task"


class FutureBackend(CascadeBackend):
    PROTOCOL = 99
