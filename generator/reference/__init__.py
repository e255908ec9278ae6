"""The numpy mirrors of the C runtime (c_runtime/): the same operations in the same order, so
that python-rti and the generated controller agree in lockstep.

    qp.py            c_runtime/qp/qp.c, qcqp.c: the dense QP and the QCQP
    fallback_law.py  c_runtime/rti/fallback_law.c: the fallback law of rung 3
    observer.py      c_runtime/rti_disturbance/observer.c: one step of the disturbance observer

They come after design/ (whose numbers they run) and before problem/ (whose subproblem is a
QP of qp.py); the prediction model they call is an argument (problem/model.py Model).
"""
