# The freeflyer ground segment: one Yamcs instance, `freeflyer`, flying the robot over the radio
# endpoint of fsw-sim (`fsw-sim --ground udp --realtime`). Web UI and HTTP API on loopback.
services:
  - class: org.yamcs.http.HttpServer
    args:
      address: 127.0.0.1
      port: 8090

# `freeflyer` flies bare packets; `mvn yamcs:run -Pframes` (pom.xml) selects `freeflyer-frames`,
# the secured space link (yamcs.freeflyer-frames.yaml).
instances:
  - ${freeflyer.instance:freeflyer}

# Relative to the directory Yamcs runs in (target/yamcs under `mvn yamcs:run`); the CI test
# points it at a temporary directory with -Dyamcs.dataDir... see ground/yamcs/README.md.
dataDir: yamcs-data

# Signs session tokens of this loopback-only server; change it for any other use.
secretKey: freeflyer-loopback-only

yamcs-web:
  tag: freeflyer

# The operator's parameter tables (Telemetry > Displays: status, base, arms, timing) and the
# station-keeping command stack (Commanding > Stacks), read from the files shipped beside etc/.
buckets:
  - name: displays
    path: displays
  - name: stacks
    path: stacks
