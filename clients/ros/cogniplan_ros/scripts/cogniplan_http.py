"""A small HTTP/JSON client of the cogniplan server, shared by the ROS nodes.

It uses Debian's python3-requests only (no grpcio/protobuf: Debian 12's are too old for the
generated stubs of clients/python), and speaks the /v1/... JSON of src/service/api.rs.
"""
import requests


class ServerError(Exception):
    """The server answered with an error body (4xx/5xx)."""

    def __init__(self, http_status, kind, message, field=None):
        super().__init__("%s (%s%s): %s" % (http_status, kind, ", field " + field if field else "", message))
        self.http_status = http_status
        self.kind = kind
        self.message = message
        self.field = field

    @property
    def retryable(self):
        return self.http_status >= 500 or self.kind in ("overloaded", "deadline", "unavailable")


class Unreachable(Exception):
    """No answer (connection refused, reset or timed out)."""


class CogniplanHttp:
    def __init__(self, base_url, timeout=5.0):
        base_url = base_url.strip()
        if "://" not in base_url:
            base_url = "http://" + base_url
        self.base = base_url.rstrip("/")
        self.timeout = timeout
        self.session = requests.Session()

    def _call(self, method, path, body=None):
        try:
            r = self.session.request(method, self.base + path, json=body, timeout=self.timeout)
        except requests.exceptions.InvalidJSONError as e:
            # NaN or infinity in the body: the request's fault, not the network's.
            raise ServerError(400, "invalid", "the request cannot be sent as JSON: %s" % e) from e
        except requests.RequestException as e:
            raise Unreachable("%s %s: %s" % (method, path, e.__class__.__name__ + ": " + str(e))) from e
        if r.status_code >= 400:
            try:
                j = r.json()
                raise ServerError(r.status_code, j.get("error", "?"), j.get("message", r.text), j.get("field"))
            except ValueError:
                raise ServerError(r.status_code, "http", r.text[:300])
        return r.json()

    # planner
    def info(self):
        return self._call("GET", "/v1/info")

    def stream_open(self, req):
        return self._call("POST", "/v1/streams", req)

    def stream_step(self, session, req):
        return self._call("POST", "/v1/streams/" + session, req)

    def stream_close(self, session):
        try:
            return self._call("DELETE", "/v1/streams/" + session)
        except (Unreachable, ServerError):
            return None

    # simulator
    def sim_reset(self, req):
        return self._call("POST", "/v1/simulator/reset", req)

    def sim_step(self, session, waypoint=None, planner=None):
        body = {"session": session}
        if waypoint is not None:
            body["waypoint"] = {"x": int(waypoint[0]), "y": int(waypoint[1])}
        if planner is not None:
            body["planner"] = planner
        return self._call("POST", "/v1/simulator/step", body)["state"]

    def sim_observe(self, session, belief=True):
        return self._call("POST", "/v1/simulator/observe", {"session": session, "belief": belief})

    def sim_close(self, session):
        try:
            return self._call("POST", "/v1/simulator/close", {"session": session})
        except (Unreachable, ServerError):
            return None
