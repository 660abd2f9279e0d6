"""A client of tui-irl's documented Python API, for the type checkers (tests/test_types.py).

It is type-checked, never run: pyright (basic mode) checks it the way a user's editor would,
through the package's ``py.typed``. Each line uses the API as the README shows it, and the
annotations state the types a user relies on. The file has no ``test_`` prefix, so pytest does
not collect it.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import tui_irl
import tui_irl.core
from tui_irl.analysis import SessionMetrics, session_metrics
from tui_irl.analysis.compare import Group, Run, compare, run_from_log
from tui_irl.core import (
    ENV_ID,
    Plan,
    QLearning,
    Sarsa,
    TabularAgent,
    Warehouse,
    WarehouseEnv,
    greedy_path,
    load_q,
    train,
    value_iteration,
)
from tui_irl.session import (
    Proposal,
    Session,
    SessionConfig,
    SessionLog,
    Step,
    Teacher,
    VerifyReport,
    make_teacher,
    open_log,
    read_log,
    rebuild,
    verify,
)
from tui_irl.session.loop import Sink
from tui_irl.session.protocol import Protocol, load_protocol
from tui_irl.session.study import Participant, Study, study_status
from tui_irl.session.writer import LogWriter


def gymnasium_use() -> None:
    """The README's Python API example, with both agents."""
    gym.register_envs(tui_irl)
    env = gym.make("tui_irl/Warehouse-v0", render_mode="ansi")
    agent = tui_irl.core.QLearning(n_states=16, n_actions=4, alpha=0.5, gamma=0.9, epsilon=0.1,
                                   epsilon_decay=0.99, epsilon_min=0.01, rng=np.random.default_rng(0))
    obs, info = env.reset(seed=0)
    action, explored = agent.act(obs)
    obs2, reward, terminated, truncated, info = env.step(action)
    agent.update(obs, action, float(reward), obs2, terminated)
    agent.end_episode()
    was_random: bool = explored
    sarsa = Sarsa(n_states=16, n_actions=4, alpha=0.5, gamma=0.9, epsilon=0.1, rng=np.random.default_rng(0))
    sarsa.update(obs, action, float(reward), obs2, terminated, next_action=0)
    table: np.ndarray = sarsa.q
    print(was_random, table.shape, ENV_ID)


def warehouse_env() -> None:
    """``WarehouseEnv`` is a Gymnasium environment; its ``unwrapped`` is itself."""
    env = WarehouseEnv(layout="shelves-6x6")
    same: WarehouseEnv = env.unwrapped
    model: Warehouse = Warehouse()
    base: Warehouse = model.unwrapped
    as_gym: gym.Env = env
    state, _ = env.reset(seed=1)
    first: int = state
    n: int = env.n_states
    plan: Plan = value_iteration(env, 0.9)
    print(same.layout, base.n_states, as_gym.action_space, first, n, plan.optimal)


def training() -> None:
    """``train``, ``greedy_path``, saving and loading a Q-table."""
    env = gym.make("CliffWalking-v1")
    agents: list[TabularAgent] = []
    for cls in (QLearning, Sarsa):
        agent = cls(n_states=48, n_actions=4, alpha=0.5, gamma=1.0, epsilon=0.1, rng=np.random.default_rng(0))
        returns: np.ndarray = train(agent, env, 500, np.random.default_rng(100))
        rows = [s // 12 for s in greedy_path(agent, env)]
        agent.save(f"cliff-{agent.name}.npy")
        agents.append(agent)
        print(returns[-100:].mean(), rows)
    q: np.ndarray = load_q("cliff-q.npy")
    loaded = QLearning.load("cliff-q.npy", alpha=0.5, gamma=1.0, epsilon=0.1, rng=np.random.default_rng(0))
    print(q.shape, loaded.q.shape, len(agents))


def a_session(folder: Path) -> SessionLog:
    """A session written to a log: proposals, feedback, the teacher, undo, close."""
    cfg = SessionConfig(algo="sarsa", episodes=3, seed=7, teacher="oracle")
    writer: LogWriter = open_log(cfg, folder)
    sink: Sink = writer
    session = Session(cfg, sink=open_log(cfg, folder))
    proposal: Proposal = session.propose()
    step: Step = session.feedback("accept", 1.0)
    session.undo()
    while not session.finished:
        step = session.teacher_step()
    session.close()
    print(proposal.action, step.reward, sink)
    writer.close()
    return read_log(writer.path)


def replaying(log: SessionLog) -> None:
    """Verify, rebuild, the metrics and a comparison."""
    report: VerifyReport = verify(log)
    identical: bool = report.ok
    session: Session = rebuild(log, frames=2)
    metrics: SessionMetrics = session_metrics(log)
    runs: list[Run] = [run_from_log(log), run_from_log(log)]
    groups: list[Group] = compare(runs, ("algo",))
    print(identical, session.step_count, metrics.success_rate, groups[0].runs)


def teachers(plan: Plan) -> None:
    """A teacher built from its spec."""
    teacher: Teacher = make_teacher("noisy:0.2", plan, np.random.default_rng(0), 1.0)
    print(teacher)


def a_study(path: Path, root: Path) -> None:
    """The study API: a protocol, its study, one participant's sessions."""
    protocol: Protocol = load_protocol(path)
    study = Study(protocol, root, force=False)
    with study.participant("p01") as person:
        participant: Participant = person
        participant.begin()
        item = participant.next_item()
        while item is not None:
            kind, entry = item
            if kind == "session":
                cfg, header = participant.start(entry, seed=1)
                writer = open_log(cfg, participant.folder, study=header)
                participant.running(entry, writer.path)
                session = Session(cfg, sink=writer)
                while not session.finished:
                    session.teacher_step()
                session.close()
                participant.complete(entry)
            else:
                participant.answer(entry, [None] * len(protocol.questions))
            item = participant.next_item()
    statuses: list[dict] = study_status(study.folder)
    print(statuses)
