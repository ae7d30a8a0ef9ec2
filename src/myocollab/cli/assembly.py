"""CLI commands: `myocollab demos ...` (leader-follower demonstrations)."""

from __future__ import annotations

from pathlib import Path

import typer

from myocollab.cli._common import console, fail, seed_everything

demos_app = typer.Typer(no_args_is_help=True)


@demos_app.command("simulate")
def simulate(
    n: int = typer.Option(10, "--n", help="Number of demonstrations."),
    out: Path = typer.Option(..., "--out", help="Output file: .csv, .npz or .h5 (myocollab.data.demos)."),
    seed: int = typer.Option(0, "--seed", help="Master seed (leader, follower and noise per demonstration)."),
    plot: Path | None = typer.Option(None, "--plot", help="Also save Figure 6 (demo 0, Y axis) to this PNG/PDF."),
) -> None:
    """Simulate leader-follower peg-in-hole demonstrations (paper section 3.3.2, Figure 5)."""
    from rich.progress import Progress

    from myocollab.data.demos import write_demos
    from myocollab.sim.assembly.demos import simulate_demos

    if n < 1:
        fail(f"--n must be >= 1, got {n}")
    if out.suffix.lower() not in (".csv", ".npz", ".h5"):
        fail(f"--out must end in .csv, .npz or .h5, got {out.name!r}")
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        fail(f"--plot must end in .png, .pdf or .svg, got {plot.name!r}")
    seed_everything(seed)
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("demonstrations", total=n)
        demos = simulate_demos(n, seed=seed, progress=lambda i: progress.advance(task))
    out.parent.mkdir(parents=True, exist_ok=True)
    write_demos(demos, out)
    ok = sum(bool(d.meta.get("success")) for d in demos)
    times = [d.meta["assembly_time_s"] for d in demos if d.meta.get("assembly_time_s") is not None]
    mean_t = f"{sum(times) / len(times):.1f} s" if times else "n/a"
    console.print(f"wrote {n} demonstrations to {out}: {ok}/{n} assembled, mean assembly time {mean_t}")
    if plot is not None:
        from myocollab.report.assembly import plot_demo_phases

        plot_demo_phases(demos[0], plot, axis=1)
        console.print(f"wrote Figure 6 to {plot}")


@demos_app.command("plot")
def plot(
    demos_file: Path = typer.Argument(..., help="Demonstrations (.npz or .h5 keep the phase labels; .csv does not)."),
    out: Path = typer.Option(..., "--out", help="Figure file (.png, .pdf, .svg)."),
    demo: int = typer.Option(0, "--demo", help="Index of the demonstration in the file."),
    axis: str = typer.Option("y", "--axis", help="x, y or z (the paper's Figure 6 shows y)."),
) -> None:
    """Figure 6: one demonstration's force and speed along an axis with the sub-motions shaded."""
    from myocollab.data.demos import read_demos
    from myocollab.report.assembly import plot_demo_phases

    ax = {"x": 0, "y": 1, "z": 2}.get(axis.lower())
    if ax is None:
        fail(f"--axis must be x, y or z, got {axis!r}")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        fail(f"--out must end in .png, .pdf or .svg, got {out.name!r}")
    if not demos_file.is_file():
        fail(f"{demos_file}: no such file")
    try:
        demos = read_demos(demos_file)
    except (ValueError, OSError) as exc:
        fail(str(exc))
    if not 0 <= demo < len(demos):
        fail(f"--demo {demo} out of range: {demos_file} holds {len(demos)} demonstration(s)")
    try:
        plot_demo_phases(demos[demo], out, axis=ax)
    except ValueError as exc:
        fail(str(exc))
    console.print(f"wrote {out}")
