"""``make cluster``: the bed's hosts and services, up until Ctrl-C, then all taken down."""

from __future__ import annotations

import signal
import sys

from .bed import Bed


def main() -> None:
    bed = Bed()
    with bed.running():
        token = bed.start_all()
        print(f"The bed is up, under {bed.root} (Ctrl-C takes it all down):")
        for host in bed.hosts.values():
            print(f"  {host.name:10} {host.address:14} {', '.join(host.processes) or 'postgres'}")
        print(f"  API:       {bed.api_url('api-1')}  {bed.api_url('api-2')}")
        print(f"  database:  {bed.database_url}")
        print(f"  store:     {bed.store_url} (s3://arcball/bed)")
        print(f"  scheduler: {bed.scheduler}")
        print(f"  an admin token: {token}")
        print(f"  try: curl -H 'Authorization: Bearer {token}' {bed.api_url('api-2')}/readyz")
        sys.stdout.flush()
        signal.sigwait({signal.SIGINT, signal.SIGTERM})


if __name__ == "__main__":
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    main()
