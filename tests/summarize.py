"""Sums the JUnit XML reports of every test run (gtest and pytest) into one line:
'N passed, N failed, N skipped'. Exits 1 when anything failed or nothing ran.

A test binary that dies (a crash, a sanitizer abort, a timeout) may leave no report, or one
without the failing case: meson's log (testlog.json beside the reports' build) says it did
not pass, and it counts as one failure then."""
import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

def main(folder):
    passed = failed = skipped = 0
    failures = []
    for report in sorted(Path(folder).glob("*.xml")):
        try:
            root = ET.parse(report).getroot()
        except ET.ParseError as e:
            failed += 1
            failures.append(f"{report.name}: unreadable report ({e})")
            continue
        for case in root.iter("testcase"):
            name = f"{case.get('classname')}.{case.get('name')}"
            if case.find("failure") is not None or case.find("error") is not None:
                failed += 1
                failures.append(name)
            elif case.find("skipped") is not None or case.get("result") == "skipped" \
                    or case.get("status") == "notrun":
                skipped += 1
            else:
                passed += 1
    log = Path(folder).parent / "meson-logs" / "testlog.json"
    if log.exists():
        for line in log.read_text(errors="replace").splitlines():
            try:
                test = json.loads(line)
            except ValueError:
                continue
            result = test.get("result", "")
            if result in ("OK", "SKIP", "EXPECTEDFAIL"):
                continue
            name = test.get("name", "?")
            report = Path(folder) / f"{name}.xml"
            reported = False
            if report.exists():
                try:
                    root = ET.parse(report).getroot()
                    reported = any(c.find("failure") is not None or c.find("error") is not None
                                   for c in root.iter("testcase"))
                except ET.ParseError:
                    reported = True  # counted above as unreadable
            if not reported:
                failed += 1
                failures.append(f"{name}: {result} (the test binary ended without reporting a failing case)")
    for f in failures:
        print(f"FAILED: {f}")
    print(f"{passed} passed, {failed} failed, {skipped} skipped")
    return 1 if failed or passed == 0 else 0

if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
