# Profiles for the runner's own tests (test/test_runner.py); scripts relative to this file.
scheduling_classes:
  fast: {nice: -3, policy: rr, priority: 7}
  lazy: {nice: 5}
profiles:
  classes:
    description: nodes in the scheduling classes above (and one in the default)
    nodes:
      - {name: quick, script: nodes/dummy_node.py, scheduling: fast}
      - {name: idle, script: nodes/dummy_node.py, scheduling: lazy}
      - {name: plain, script: nodes/dummy_node.py}
  twofail:
    description: one node dies by itself, another fails while being stopped; both are named
    nodes:
      - {name: first, script: nodes/dummy_node.py, args: [--die-after, '1.0', --exit-code, '3']}
      - {name: second, script: nodes/dummy_node.py, args: [--fail-on-sigint, '4']}
      - {name: fine, script: nodes/dummy_node.py}
  dies:
    description: one node exits with code 3 after 1.5 s; the others must be stopped
    nodes:
      - {name: quitter, script: nodes/dummy_node.py, args: [--die-after, '1.5', --exit-code, '3']}
      - {name: steady, script: nodes/dummy_node.py}
      - {name: parent, script: nodes/dummy_node.py, args: [--grandchild]}
  steady:
    description: nodes that run until stopped, some of them stubborn
    nodes:
      - {name: polite, script: nodes/dummy_node.py, params: {answer: 42}}
      - {name: deaf, script: nodes/dummy_node.py, args: [--ignore-sigint]}
      - {name: stubborn, script: nodes/dummy_node.py, args: [--ignore-sigint, --ignore-sigterm]}
      - {name: parent, script: nodes/dummy_node.py, args: [--grandchild]}
  robots:
    description: a shared node and one per robot (an arena's per_robot nodes)
    variables: {robots: '2'}
    nodes:
      - {name: shared, script: nodes/dummy_node.py, params: {arena_robots: '${arena_robots}'}}
      - {name: each, script: nodes/dummy_node.py, per_robot: true, args: [--name, '${robot}'],
         params: {speed: 0.1}}
  finishes:
    description: a node with on_exit shutdown ends the graph with exit code 0
    nodes:
      - {name: job, script: nodes/dummy_node.py, args: [--die-after, '0.5', --exit-code, '0'], on_exit: shutdown, ros_args: false}
      - {name: steady, script: nodes/dummy_node.py}
  link:
    description: two nodes talk through a linked pty pair made by the runner
    pty_pairs:
      link: [a, b]
    nodes:
      - {name: left, script: nodes/dummy_node.py, args: [--name, left, --pty, '${link.a}']}
      - {name: right, script: nodes/dummy_node.py, args: [--name, right, --pty, '${link.b}']}
  plain:
    description: two plain nodes (the runner itself gets SIGKILLed in a test)
    nodes:
      - {name: one, script: nodes/dummy_node.py}
      - {name: two, script: nodes/dummy_node.py}
  respawns:
    description: a node that keeps dying is respawned twice (its limit), then fails the graph
    nodes:
      - {name: flaky, script: nodes/dummy_node.py, args: [--die-after, '0.3', --exit-code, '3'],
         respawn: true, respawn_delay: 0.2, respawn_backoff: 1.5, respawn_limit: 2}
      - {name: steady, script: nodes/dummy_node.py}
  resets:
    description: a node that runs longer than its respawn_reset each time is always restarted
    nodes:
      - {name: flaky, script: nodes/dummy_node.py, args: [--die-after, '0.8', --exit-code, '3'],
         respawn: true, respawn_delay: 0.2, respawn_backoff: 3.0, respawn_limit: 2,
         respawn_reset: 0.5}
  needs:
    description: a profile with a required path variable (like replay's bag)
    variables: {bag: ''}
    required: [bag]
    nodes:
      - {name: one, script: nodes/dummy_node.py, args: ['${bag}']}
  slowbuild:
    description: a node dies while a Glory node is still building (seconds, on a loaded machine)
    nodes:
      - {name: quitter, script: nodes/dummy_node.py, args: [--die-after, '0.3', --exit-code, '3']}
      - {name: builder, script: nodes/slow_build_node.py, args: [--build-s, '4.0']}
