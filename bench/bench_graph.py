"""Benchmark of the node graph; the same as `fts-control bench-graph` (see its --help).

    PYTHONPATH=. .venv/bin/python bench/bench_graph.py --realtime-duration 60 --repeats 3
"""

import argparse
import sys

from fts_control.commands import bench_graph

if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="bench_graph")
    subparsers = parser.add_subparsers(dest="command")
    bench_graph.add_parser(subparsers)
    sys.exit(bench_graph.run(parser.parse_args(["bench-graph", *sys.argv[1:]])))
