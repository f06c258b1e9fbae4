"""
The preference explorer: steer a live robot across its Pareto front from a web page.

``hypermorl-explorer`` (:mod:`.main`) starts, or with ``--attach`` joins, a ``sim_bridge`` and
``controller`` pair and serves one page on loopback.  The pieces, bottom up:

* :mod:`.watcher`: a ROS node that publishes ``preference`` and watches the pair (the
  controller's active preference, the bridge's per-step objectives, episode returns, clock and
  status), and :class:`.watcher.RobotView`, which draws the robot from its joint states with
  MuJoCo's offscreen renderer;
* :mod:`.front`: the model's front, the dense grid behind target queries (evaluated in the
  background when not cached beside the model);
* :mod:`.web`: the JSON API and the live WebSocket channel (aiohttp), and the page in
  ``page/`` (plain JavaScript, plotly.js served from the ``plotly`` package: no CDN).
"""
