#!/usr/bin/env python3
"""Checks deploy/k8s/ beyond schema validity: the properties the deployment relies on.

Stdlib plus PyYAML. Exit 1 with one line per broken property.
"""
import os
import pathlib
import re
import sys

import yaml

K8S = pathlib.Path(__file__).resolve().parent.parent / "deploy" / "k8s"


def load(name):
    docs = [d for d in yaml.safe_load_all((K8S / name).read_text()) if d is not None]
    if len(docs) != 1:
        raise SystemExit(f"{name}: expected one document, found {len(docs)}")
    return docs[0]


def main():
    problems = []

    def check(cond, what):
        if not cond:
            problems.append(what)

    dep = load("deployment.yaml")
    svc = load("service.yaml")
    hpa = load("hpa.yaml")
    pdb = load("pdb.yaml")
    kust = load("kustomization.yaml")

    labels = dep["spec"]["selector"]["matchLabels"]
    pod = dep["spec"]["template"]["spec"]
    check(dep["spec"]["replicas"] == 3, "deployment: replicas 3")
    check(
        all(dep["spec"]["template"]["metadata"]["labels"].get(k) == v for k, v in labels.items()),
        "deployment: template labels match the selector",
    )
    (c,) = pod["containers"]
    env = {e["name"]: e["value"] for e in c["env"]}
    check(all(k.startswith("ROTSVC_") for k in env), "deployment: env is ROTSVC_* only")
    grace = int(env.get("ROTSVC_SHUTDOWN_GRACE", "30"))
    drain = int(env.get("ROTSVC_DRAIN", "0"))
    pre_stop = c.get("lifecycle", {}).get("preStop", {}).get("sleep", {}).get("seconds", 0)
    check(
        pod["terminationGracePeriodSeconds"] > pre_stop + drain + grace,
        f"deployment: terminationGracePeriodSeconds {pod['terminationGracePeriodSeconds']} > "
        f"preStop {pre_stop} + ROTSVC_DRAIN {drain} + ROTSVC_SHUTDOWN_GRACE {grace}",
    )
    # Every ROTSVC_* variable should be one the binary reads (clap ignores unknown ones, so a
    # renamed setting would silently fall back to its default). A warning: the manifest may
    # name settings of a newer service than this checkout's.
    config_rs = pathlib.Path(
        os.environ.get("ROTSVC_CONFIG_RS", K8S.parent.parent / "src" / "config.rs")).read_text()
    known = set(re.findall(r'env\s*=\s*"(ROTSVC_[A-Z0-9_]+)"', config_rs))
    for name in sorted(set(env) - known):
        print(f"WARN deployment env {name} is not read by this checkout's src/config.rs")
    for name in sorted(known - set(env)):
        print(f"note: {name} is left at its default")
    port = int(env["ROTSVC_BIND"].rsplit(":", 1)[1])
    check(
        any(p["containerPort"] == port and p["name"] == "http" for p in c["ports"]),
        "deployment: containerPort named http matches ROTSVC_BIND",
    )
    check(c["readinessProbe"]["httpGet"]["path"] == "/readyz", "readiness probe on /readyz")
    check(c["livenessProbe"]["httpGet"]["path"] == "/healthz", "liveness probe on /healthz")
    sc = c["securityContext"]
    psc = pod["securityContext"]
    check(psc.get("runAsNonRoot") is True and psc.get("runAsUser") == 65532, "pod runs as 65532")
    check(sc.get("readOnlyRootFilesystem") is True, "readOnlyRootFilesystem")
    check(sc.get("allowPrivilegeEscalation") is False, "allowPrivilegeEscalation false")
    check(sc.get("capabilities", {}).get("drop") == ["ALL"], "capabilities drop ALL")
    lim = c["resources"]["limits"]["memory"]
    check(lim.endswith("Gi") and float(lim[:-2]) >= 1, "memory limit >= 1Gi for 256 MiB bodies")
    check("cpu" in c["resources"]["requests"], "a CPU request (the HPA's base)")

    check(svc["spec"]["type"] == "ClusterIP", "service: ClusterIP")
    check(svc["spec"]["selector"] == labels, "service: selector is the deployment's")
    (sp,) = svc["spec"]["ports"]
    check(sp["port"] == 80 and sp["targetPort"] in ("http", port), "service: 80 -> http")

    check(hpa["apiVersion"] == "autoscaling/v2", "hpa: autoscaling/v2")
    check(hpa["spec"]["scaleTargetRef"]["name"] == dep["metadata"]["name"], "hpa: targets it")
    check((hpa["spec"]["minReplicas"], hpa["spec"]["maxReplicas"]) == (2, 10), "hpa: 2..10")
    (m,) = hpa["spec"]["metrics"]
    check(
        m["resource"]["name"] == "cpu" and m["resource"]["target"]["averageUtilization"] == 70,
        "hpa: CPU 70%",
    )
    check(pdb["spec"]["selector"]["matchLabels"] == labels, "pdb: selector is the deployment's")
    listed = set(kust["resources"])
    on_disk = {p.name for p in K8S.glob("*.yaml")} - {"kustomization.yaml"}
    check(listed == on_disk, f"kustomization lists every manifest: {sorted(on_disk - listed)}")

    for p in problems:
        print(f"FAIL {p}")
    if problems:
        return 1
    print("deploy/k8s: all properties hold")
    return 0


if __name__ == "__main__":
    sys.exit(main())
