"""CLI command ``serve``: the MAPE-K loop of ``deploy`` as an HTTP and WebSocket service."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Unpack

import typer

from save_odd.cli.app import err_console
from save_odd.cli.common import (
    CheckEveryOpt,
    ForgettingOpt,
    LoopDesignsOpt,
    LoopPropOpt,
    LoopSettings,
    MaxSinksOpt,
    loop_settings,
)

if TYPE_CHECKING:
    from save_odd.service import ServiceSetup

__all__ = ["build_setup", "register", "serve"]


def build_setup(
    scenario_file: Path, designs: str, knowledge: Path, **loop: Unpack[LoopSettings]
) -> ServiceSetup:
    """What ``deploy`` gives its SAVE arm, for a service: scenario, designs and configuration.

    Args:
        scenario_file: The deployment scenario (YAML).
        designs: A ``save-odd design`` folder, or ``auto`` (a small study in
            ``KNOWLEDGE_DIR/designs``, reused when it is there).
        knowledge: The knowledge base.
        **loop: The SAVE loop's settings (:class:`~save_odd.cli.common.LoopSettings`:
            ``properties``, ``forgetting``, ``max_sinks``, ``check_every``), as ``deploy``'s.

    Returns:
        The setup :func:`~save_odd.service.create_app` opens.
    """
    from save_odd.domain.defaults import DESIGNS_FOLDER, REPORT_FILE
    from save_odd.domain.deploy import auto_designs, auto_summary, deploy_config, load_portfolio
    from save_odd.domain.registry import read_domain_scenario
    from save_odd.odd import ODD
    from save_odd.service import ServiceSetup

    dom, sc = read_domain_scenario(scenario_file)
    config = deploy_config(dom, sc, **loop)
    if designs == "auto":
        folder = knowledge.parent / DESIGNS_FOLDER
        if (folder / REPORT_FILE).is_file():
            portfolio = load_portfolio(dom, folder)
        else:
            status = f"designing {dom.name} controllers (auto: {auto_summary(dom)})"
            with err_console.status(status):
                portfolio = auto_designs(dom, sc, folder, properties=config.properties)
    else:
        portfolio = load_portfolio(dom, designs)
    return ServiceSetup(
        knowledge=knowledge,
        model=portfolio.scgs[portfolio.initial],
        config=config,
        odd=ODD.from_yaml(sc.odd_path()),
        candidates=portfolio.scgs,
        controller=portfolio.initial,
        efficiency=portfolio.efficiency,
    )


def _listen(host: str, port: int) -> socket.socket:
    """A bound socket on ``host:port`` (port 0: one the OS picks)."""
    family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    sock.listen(128)
    return sock


KnowledgeOpt = Annotated[
    Path, typer.Option("--knowledge", help="Knowledge base (SQLite; resumed when it exists).")
]
HostOpt = Annotated[str, typer.Option("--host", help="Address to listen on.")]
PortOpt = Annotated[int, typer.Option("--port", help="Port (0: any free one).")]
TokenFileOpt = Annotated[
    Path | None,
    typer.Option(
        "--token-file", help="File holding the bearer token (default: the SAVE_ODD_TOKEN variable)."
    ),
]
MaxBatchOpt = Annotated[int, typer.Option("--max-batch", help="Most observations in one request.")]
MaxBodyOpt = Annotated[
    int, typer.Option("--max-body-bytes", help="Largest request body or message.")
]
MaxConnectionsOpt = Annotated[
    int, typer.Option("--max-connections", help="Most open connections (more are closed).")
]
RequestTimeoutOpt = Annotated[
    float,
    typer.Option(
        "--request-timeout", help="Seconds a request may take to send its headers or body."
    ),
]


def serve(
    scenario_file: Annotated[Path, typer.Argument(help="Deployment scenario (YAML).")],
    designs: LoopDesignsOpt = "auto",
    knowledge: KnowledgeOpt = Path("runs/serve/knowledge.sqlite"),
    host: HostOpt = "127.0.0.1",
    port: PortOpt = 8700,
    token_file: TokenFileOpt = None,
    prop: LoopPropOpt = None,
    forgetting: ForgettingOpt = None,
    max_sinks: MaxSinksOpt = None,
    check_every: CheckEveryOpt = None,
    max_batch: MaxBatchOpt = 1000,
    max_body: MaxBodyOpt = 1_048_576,
    max_connections: MaxConnectionsOpt = 256,
    request_timeout: RequestTimeoutOpt = 10.0,
) -> None:
    """Serve the SAVE loop of `deploy` over HTTP: observations in, decisions out."""
    from save_odd.io.numbers import check_option
    from save_odd.service import Limits, check_bind, create_app, load_token
    from save_odd.service.guard import check_descriptors, server_config

    check_option(port, "--port", ge=0, le=65535, integer=True)
    check_option(max_batch, "--max-batch", ge=1, le=100_000, integer=True)
    check_option(max_body, "--max-body-bytes", ge=1024, le=1 << 30, integer=True)
    check_option(max_connections, "--max-connections", ge=1, le=100_000, integer=True)
    check_option(request_timeout, "--request-timeout", gt=0, le=3600)
    loop = loop_settings(prop, forgetting, max_sinks, check_every)
    limits = Limits(
        max_body_bytes=max_body,
        max_batch=max_batch,
        max_connections=max_connections,
        header_timeout_s=request_timeout,
        body_timeout_s=request_timeout,
    )
    token = load_token(token_file)
    check_bind(host, token)
    setup = build_setup(scenario_file, designs, knowledge, **loop)
    check_descriptors(limits)
    sock = _listen(host, port)
    application = create_app(setup, token=token, limits=limits)
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    n = setup.model.n_situations
    err_console.print(
        f"save-odd serve: resumed {application.state.host.loop.knowledge.summary()}",
        soft_wrap=True,
        markup=False,
        highlight=False,
    )
    err_console.print(
        f"save-odd serve: http://{shown}:{bound} ({n} situations, knowledge {knowledge}, "
        f"{'token required' if token else 'no token: loopback only'})",
        soft_wrap=True,
    )
    import uvicorn

    uvicorn.Server(server_config(application, limits)).run(sockets=[sock])


def register(app: typer.Typer) -> None:
    """Add this module's command to ``app``."""
    app.command("serve")(serve)
