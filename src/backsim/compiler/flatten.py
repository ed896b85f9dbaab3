"""Pass 1: flatten a hierarchical model into one equation system (Modelica semantics).

Every variable and parameter gets its hierarchical name (``cylinder.p_A``; the system's
own name is left out). Connections become equations: in each connection set the potential
variables are equal and the flow variables sum to zero, counting a connector seen from
outside its component with a minus sign. The flow of an inside connector that is not
connected is zero. Signal connections make the two signals equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from backsim.compiler.ir import (
    EquationInfo,
    FlatModel,
    KnownSignal,
    ParameterInfo,
    VariableInfo,
    derivative_name,
)
from backsim.model.component import Component, Connector, ModelError
from backsim.model.expr import Equation, time
from backsim.model.model import Model
from backsim.model.signal import Signal
from backsim.model.variables import Parameter, Variable

__all__ = ["flatten"]


@dataclass
class _Collected:
    variables: list[tuple[str, Variable, str]]
    parameters: list[tuple[str, Parameter, str]]
    equations: list[tuple[Equation, str]]
    connections: list[tuple[object, object, Component]]
    bindings: list[tuple[Variable, Signal, str]]


def flatten(model: Model) -> FlatModel:
    """Flatten ``model`` into a :class:`~backsim.compiler.ir.FlatModel`."""
    system = model.system
    got = _Collected([], [], [], [], [])
    _collect(system, "", got)

    par_names = {id(par): full for full, par, _ in got.parameters}

    def limit(value: object, full: str) -> float | str | None:
        if isinstance(value, Parameter):
            if id(value) not in par_names:
                raise ModelError(f"{full}: its limit is a parameter of another model")
            return par_names[id(value)]
        return value  # type: ignore[return-value]

    var_index: dict[int, int] = {}
    infos: list[VariableInfo] = []
    symbols: list[tuple[ca.SX, ...]] = []
    old: list[ca.SX] = []
    new: list[ca.SX] = []
    for full, var, comp in got.variables:
        var_index[id(var)] = len(infos)
        infos.append(
            VariableInfo(
                name=full,
                unit=var.unit,
                start=var.start,
                nominal=var.nominal,
                min=limit(var.min, full),
                max=limit(var.max, full),
                fixed=var.fixed,
                state_select=var.state_select,
                causality=var.causality,
                description=var.description,
                component=comp,
            )
        )
        syms = tuple(ca.SX.sym(derivative_name(full, k)) for k in range(var.max_order + 1))
        symbols.append(syms)
        for k in range(var.max_order + 1):
            old.append(var.derivative_symbol(k))
            new.append(syms[k])

    par_infos: list[ParameterInfo] = []
    par_syms: list[ca.SX] = []
    for full, par, comp in got.parameters:
        par_infos.append(
            ParameterInfo(full, par.value, par.unit, par.description, comp, par.domain)
        )
        sym = ca.SX.sym(full)
        par_syms.append(sym)
        old.append(par.sx)
        new.append(sym)

    def rename(expr: ca.SX) -> ca.SX:
        return ca.substitute([expr], old, new)[0] if old else expr

    def check_owned(expr: ca.SX, where: str) -> None:
        names = {s.name() for s in new} | {time.sx.name()}
        for s in ca.symvar(expr):
            if s.name() not in names:
                raise ModelError(
                    f"{where}: the equation uses {s.name()!r}, which is not a variable or "
                    "parameter of this model (was it declared in another model, or "
                    "created outside Component.variable/parameter?)"
                )

    equations: list[EquationInfo] = []
    for eq, comp in got.equations:
        lhs, rhs = rename(eq.lhs), rename(eq.rhs)
        res = lhs - rhs
        check_owned(res, comp or "system")
        label = eq.label or f"{lhs} == {rhs}"
        equations.append(EquationInfo(res, label, comp, len(equations), 0))

    for eq in _connection_equations(got, system):
        lhs, rhs = rename(eq.lhs), rename(eq.rhs)
        check_owned(lhs - rhs, eq.label)
        equations.append(EquationInfo(lhs - rhs, f"{lhs} == {rhs}", eq.label, len(equations), 0))

    known: dict[int, KnownSignal] = {}
    for var, signal, origin in got.bindings + [
        (v, s, "prescribed") for v, s in model.prescriptions
    ]:
        if id(var) not in var_index:
            raise ModelError(
                f"{origin}: the variable {var.name!r} that it drives is not part of this model"
            )
        vi = var_index[id(var)]
        if vi in known:
            raise ModelError(
                f"{infos[vi].name} is driven twice: by {known[vi].origin} and by {origin}; "
                "free() one of them"
            )
        known[vi] = KnownSignal(vi, signal, origin)

    return FlatModel(
        variables=tuple(infos),
        symbols=tuple(symbols),
        parameters=tuple(par_infos),
        parameter_symbols=tuple(par_syms),
        equations=tuple(equations),
        known=tuple(sorted(known.values(), key=lambda k: k.variable)),
        time=time.sx,
    )


def _collect(comp: Component, path: str, got: _Collected) -> None:
    prefix = f"{path}." if path else ""
    for name, var in comp.declared_variables.items():
        got.variables.append((prefix + name, var, path))
    for name, par in comp.declared_parameters.items():
        got.parameters.append((prefix + name, par, path))
    for eq in comp.declared_equations:
        got.equations.append((eq, path))
    for a, b in comp.declared_connections:
        got.connections.append((a, b, comp))
    for var, signal in comp.declared_bindings:
        got.bindings.append((var, signal, path or comp.name))
    for child in comp.children():
        _collect(child, prefix + child.name, got)


def _connection_equations(got: _Collected, system: Component) -> list[Equation]:
    """Equations of all connection sets; each equation's label names its component."""
    parent: dict[tuple[int, str], tuple[int, str]] = {}
    members: dict[tuple[int, str], Connector] = {}

    def find(key: tuple[int, str]) -> tuple[int, str]:
        parent.setdefault(key, key)
        while parent[key] != key:
            parent[key] = parent[parent[key]]
            key = parent[key]
        return key

    eqs: list[Equation] = []
    for a, b, level in got.connections:
        if isinstance(a, Variable) and isinstance(b, Variable):
            eqs.append(Equation(a.sx, b.sx, f"connect({_sig(a)}, {_sig(b)})"))
            continue
        assert isinstance(a, Connector) and isinstance(b, Connector)
        _check_compatible(a, b)
        ka = (id(a), _side(a, level))
        kb = (id(b), _side(b, level))
        members[ka], members[kb] = a, b
        ra, rb = find(ka), find(kb)
        parent[ra] = rb

    sets: dict[tuple[int, str], list[tuple[int, str]]] = {}
    for key in members:
        sets.setdefault(find(key), []).append(key)
    for keys in sets.values():
        label = f"connection set of {', '.join(members[k].path_or_name for k in keys)}"
        first = members[keys[0]]
        for name, var in first.declared_variables.items():
            if var.kind == "potential":
                for k in keys[1:]:
                    eqs.append(Equation(var.sx, members[k].declared_variables[name].sx, label))
            elif var.kind == "flow":
                total = sum(
                    (members[k].declared_variables[name].sx * (1.0 if k[1] == "inside" else -1.0))
                    for k in keys
                )
                eqs.append(Equation(ca.SX(total), ca.SX(0), label))
            else:
                raise ModelError(
                    f"connector {first.path_or_name}: variable {name!r} is neither potential "
                    "nor flow; declare it with potential() or flow()"
                )

    # An inside connector that is not connected carries no flow.
    connected = set(members)
    for _, var, _ in got.variables:
        owner = var.owner
        if var.kind != "flow" or not isinstance(owner, Connector):
            continue
        if (id(owner), "inside") not in connected:
            eqs.append(Equation(var.sx, ca.SX(0), f"unconnected {owner.path_or_name}"))
    return eqs


def _side(conn: Connector, level: Component) -> str:
    if conn.parent is level:
        return "outside"
    if conn.parent is not None and conn.parent.parent is level:
        return "inside"
    raise ModelError(
        f"{level.path_or_name}: connect() may only use its own connectors or those of its "
        f"direct sub-components, not {conn.path_or_name}"
    )


def _check_compatible(a: Connector, b: Connector) -> None:
    ka = {n: v.kind for n, v in a.declared_variables.items()}
    kb = {n: v.kind for n, v in b.declared_variables.items()}
    if ka != kb:
        raise ModelError(
            f"cannot connect {a.path_or_name} to {b.path_or_name}: their variables differ "
            f"({sorted(ka)} vs {sorted(kb)})"
        )


def _sig(var: Variable) -> str:
    owner = var.owner
    path = owner.path_or_name if isinstance(owner, Component) else ""
    return f"{path}.{var.name}" if path else var.name
