"""httpx is the extra ``client``: importing kb-expect, or its client module, needs none, and a
client made without httpx says which extra to install. Each runs in a fresh interpreter, so
what the test process imported already does not count."""

from __future__ import annotations

import subprocess
import sys


def run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)


def test_importing_the_client_imports_no_httpx() -> None:
    done = run("import sys, kb_expect, kb_expect.client\n"
               "print('httpx' in sys.modules)")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_a_client_without_httpx_names_the_extra() -> None:
    done = run("import sys\n"
               "sys.modules['httpx'] = None  # as if it were not installed\n"
               "from kb_expect.client import Client\n"
               "from kb_expect.errors import MissingExtraError\n"
               "try:\n"
               "    Client()\n"
               "except MissingExtraError as error:\n"
               "    print(error)\n")
    assert done.returncode == 0, done.stderr
    assert "pip install 'kb-expect[client]'" in done.stdout
