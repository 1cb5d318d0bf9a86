"""Signals of any `control.TimeResponseData` by name: arrays, or a smaller response.

:func:`signals` looks a name up among the outputs, then the inputs, then the
states of a response; :func:`select` builds a new response holding only the
named signals (as outputs), optionally at a subset of the time points, e.g. to
hand a few signals of the 54-output cascade to `control.time_response_plot`
or `control.combine_time_responses`.  :func:`initial_state` is the state vector of
any system by state name.
"""

import numpy as np
import control

__all__ = ["signals", "list_signals", "select", "initial_state"]


def _groups(response):
    """(labels, 2-D data) of the outputs, inputs and states, in that order."""
    if response.ntraces > 1:
        raise ValueError(
            f"response has {response.ntraces} traces: pick one first "
            "(signals and select read single-trace responses)"
        )
    groups = []
    for labels, data in (
        (response.output_labels, response.y),
        (response.input_labels, response.u),
        (response.state_labels, response.x),
    ):
        if labels and data is not None:
            groups.append((list(labels), np.asarray(data, dtype=float).reshape(len(labels), -1)))
    return groups


def list_signals(response):
    """Every signal name of a response: outputs, then inputs, then states.

    A name that appears in more than one group (a state that is also an
    output) is listed once, where :func:`signals` finds it.

    Parameters
    ----------
    response : control.TimeResponseData

    Returns
    -------
    list of str
    """
    names = []
    for labels, _ in _groups(response):
        names += [n for n in labels if n not in names]
    return names


def signals(response, *names):
    """Signals of a response by name, from its outputs, inputs or states.

    Parameters
    ----------
    response : control.TimeResponseData
        A single-trace response (e.g. from `control.input_output_response`,
        :func:`nsvctl.simulate` or :func:`nsvctl.studies.study.simulate_cascade`).
    *names : str
        Signal names, e.g. ``"alpha"``, ``"l_ctrl"``, ``"Dhat_s[0]"``.  An
        output is found first, then an input, then a state.

    Returns
    -------
    ndarray
        Shape ``(len(names), len(response.time))``, in the order asked.

    Raises
    ------
    ValueError
        If no name is given or some are not signals of the response (the
        message lists the missing names and the available ones).

    Examples
    --------
    >>> import numpy as np, control, nsvctl
    >>> sys = control.nlsys(lambda t, x, u, p: -x + u, None, inputs="u",
    ...                     states="x", outputs="y")
    >>> resp = control.input_output_response(sys, np.linspace(0, 1, 5), 1.0)
    >>> y, u, x = nsvctl.signals(resp, "y", "u", "x")
    >>> bool(np.all(y == x)), float(u[0])
    (True, 1.0)
    """
    if not names:
        raise ValueError("signals: name at least one signal")
    index = {}
    for g, (labels, _) in enumerate(_groups(response)):
        for row, name in enumerate(labels):
            index.setdefault(name, (g, row))
    missing = [n for n in names if n not in index]
    if missing:
        raise ValueError(f"response has no signal {missing} (it has: {list_signals(response)})")
    groups = _groups(response)
    return np.vstack([groups[g][1][row] for g, row in (index[n] for n in names)])


def select(response, *names, indices=None, title=None):
    """A new response holding only the named signals, as its outputs.

    Parameters
    ----------
    response : control.TimeResponseData
    *names : str
        Signal names (see :func:`signals`); they become the outputs of the
        new response, in this order.
    indices : array_like of int, optional
        Keep only these time points (e.g. from
        :func:`nsvctl.studies.figures.envelope_indices`); default all.
    title : str, optional
        Title of the new response (default: that of ``response``).

    Returns
    -------
    control.TimeResponseData
        No inputs and no states; the time points kept.
    """
    data = signals(response, *names)
    time = np.asarray(response.time, dtype=float)
    if indices is not None:
        data, time = data[:, indices], time[indices]
    return control.TimeResponseData(
        time,
        data,
        output_labels=list(names),
        title=response.title if title is None else title,
        sysname=response.sysname,
        issiso=False,
    )


def _state_owners(system):
    """(block name, state name) of every state of ``system``, leaves of nested loops included."""
    if isinstance(system, control.InterconnectedSystem):
        return [owner for sub in system.syslist for owner in _state_owners(sub)]
    return [(system.name, label) for label in system.state_labels]


def initial_state(loop, values=None, **named):
    """Initial state vector of an interconnected loop, by state name.

    Parameters
    ----------
    loop : control.InterconnectedSystem
        Any system, e.g. a loop from :func:`nsvctl.tsm_loop` or
        :func:`nsvctl.nsv_cascade` (nested loops included).
    values : dict, optional
        ``{state label, "block.state" or state name: value}``.  A state name
        such as ``"z[0]"`` sets the state of whichever block owns it, e.g.
        ``"tsm_observer.z[0]"``.
    **named
        More values, for names that are valid Python identifiers.

    Returns
    -------
    ndarray
        Zero except where a value was given.
    """
    values = {**(values or {}), **named}
    labels = list(loop.state_labels)
    owners = _state_owners(loop)
    x0 = np.zeros(len(labels))
    for key, value in values.items():
        hits = [
            i
            for i, (block, state) in enumerate(owners)
            if key in (state, f"{block}.{state}", labels[i])
        ]
        if len(hits) != 1:
            raise ValueError(
                f"initial_state: {key!r} matches {len(hits)} states of {loop.name!r} "
                f"(states: {labels})"
            )
        x0[hits[0]] = value
    return x0
