# deform-server on Kubernetes: three replicas keeping their sessions in one
# PostgreSQL database, behind ingress-nginx routing each session to one
# replica by consistent hashing on the session id in the path
# (deploy/nginx.conf does the same with a plain nginx; tests/deploy runs that
# one, on a data directory and on PostgreSQL). docs/scale-out.md says how the
# replicas share the database.
#
#   docker build -t registry.example.com/deform:1 . && docker push registry.example.com/deform:1
#   kubectl apply -f deploy/kubernetes.yaml
#
# after setting the database password in the Secret below (twice: alone, and
# in the URL).
#
# Not tried on a cluster (there is none where the project is tested): it
# parses, its fields follow the Kubernetes v1 APIs, and its ingress-nginx
# parts follow that project's documentation and source (balancer/chash.lua,
# the validation of upstream-hash-by). Things to know:
#
# - An external, managed PostgreSQL (RDS, Cloud SQL, Azure Database, a
#   cluster run by an operator) replaces the StatefulSet and its Service:
#   leave those two out and put that database's URL in the Secret's "url",
#   e.g. postgresql://deform:PASSWORD@db.example.internal:5432/deform?sslmode=verify-full
#   (any libpq connection URI). The database must exist and the user may
#   create tables in it: the replicas make their tables on first start.
# - ingress-nginx picks the pod in Lua (balancer/chash.lua) from the value of
#   the upstream-hash-by annotation, which may name any nginx variable. The
#   variable $deform_session is defined by a `map` that only the controller's
#   own ConfigMap can add (http-snippet, last document below): a map cannot
#   go in a server or location snippet, and snippet annotations are off by
#   default anyway (allow-snippet-annotations, annotations-risk-level).
# - Unlike the plain nginx of deploy/nginx.conf, ingress-nginx's consistent
#   hashing retries a failed request on the same pod (kubernetes/ingress-nginx
#   issues 10730 and 11852), so a pod that dies takes its sessions' requests
#   down with it (502) until the readiness probe fails and the controller
#   drops the pod from the ring: about periodSeconds × failureThreshold = 4 s
#   below. Clients should retry a 502/503/504. Planned stops are clean: the
#   preStop pause lets the controller drop the pod before it stops listening.
# - A weights job's id starts with its shape's id, so its polls hash to the
#   pod holding the shape, which runs the job. After the ring changed (a pod
#   came or went) that may be another pod, which answers 404, and
#   ingress-nginx cannot pass it on as deploy/nginx.conf does: then poll
#   GET /v1/shapes/{id} (its "weights" appear when the job is done).
# - The ingress-nginx project stops being maintained in March 2026; a
#   Gateway API implementation that hashes on a request value would replace
#   the Ingress below (most hash on a header or a cookie, not on a part of
#   the path).
---
# The database's password, and the URL the replicas connect with, which holds
# it too. Replace "change-me" in both before the first apply, e.g. by
# PASSWORD="$(openssl rand -hex 24)" (hex needs no escaping in a URL); or
# leave this document out and make the Secret outside this file:
#   kubectl create secret generic deform-postgres \
#     --from-literal=password="$PASSWORD" \
#     --from-literal=url="postgresql://deform:$PASSWORD@postgres:5432/deform"
# The database keeps the password it was first started with: changing it
# later takes an ALTER ROLE deform PASSWORD '...' as well.
apiVersion: v1
kind: Secret
metadata:
  name: deform-postgres
  labels:
    app.kubernetes.io/name: deform
type: Opaque
stringData:
  password: change-me
  url: postgresql://deform:change-me@postgres:5432/deform
---
# One PostgreSQL primary, on a volume of its own that one node mounts
# (ReadWriteOnce). Every session of every replica is in it: back it up
# (docs/scale-out.md: pg_dump -Fc).
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: postgres
  labels:
    app.kubernetes.io/name: deform-postgres
spec:
  serviceName: postgres
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: deform-postgres
  template:
    metadata:
      labels:
        app.kubernetes.io/name: deform-postgres
    spec:
      # The image stops on SIGINT (a fast shutdown: open transactions are
      # rolled back, every committed one is on disk).
      terminationGracePeriodSeconds: 60
      securityContext:
        # The image's user "postgres".
        runAsUser: 999
        runAsGroup: 999
        runAsNonRoot: true
        fsGroup: 999
        fsGroupChangePolicy: OnRootMismatch
      containers:
        - name: postgres
          image: postgres:15
          env:
            - name: POSTGRES_USER
              value: deform
            - name: POSTGRES_DB
              value: deform
            - name: POSTGRES_PASSWORD
              valueFrom:
                secretKeyRef:
                  name: deform-postgres
                  key: password
            # A folder below the mount point: the volume's root may hold
            # lost+found, and initdb wants an empty folder.
            - name: PGDATA
              value: /var/lib/postgresql/data/pgdata
          ports:
            - name: postgres
              containerPort: 5432
          readinessProbe:
            exec:
              command: ["pg_isready", "-h", "127.0.0.1", "-U", "deform", "-d", "deform"]
            periodSeconds: 5
            timeoutSeconds: 3
          livenessProbe:
            exec:
              command: ["pg_isready", "-h", "127.0.0.1", "-U", "deform", "-d", "deform"]
            initialDelaySeconds: 30
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/postgresql/data
            # The server's Unix socket and lock file.
            - name: run
              mountPath: /var/run/postgresql
      volumes:
        - name: run
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        # storageClassName: a class of your cluster (the default one when unset)
        resources:
          requests:
            storage: 20Gi
---
# postgres:5432 for the replicas: headless, so the name resolves to the pod
# itself (postgres-0.postgres is the same pod by its stable name).
apiVersion: v1
kind: Service
metadata:
  name: postgres
  labels:
    app.kubernetes.io/name: deform-postgres
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: deform-postgres
  ports:
    - name: postgres
      port: 5432
      targetPort: postgres
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: deform
  labels:
    app.kubernetes.io/name: deform
spec:
  replicas: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: deform
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # One pod at a time, a new one ready before an old one goes: each step
      # moves about a third of the sessions, which refactor on first use.
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: deform
    spec:
      # Replicas starting together on an empty database agree on one sample
      # shape (its id is claimed in the database). A replica reads a session
      # when it is first asked for it, not at start-up. One that cannot reach
      # the database when it starts exits, and is restarted until it can
      # (the first start of everything, before postgres-0 is ready); later
      # outages are answered 503 storage_unavailable and need no restart.
      # SIGTERM (the image's STOPSIGNAL) makes the server stop accepting,
      # finish the requests in flight and write the changed sessions.
      terminationGracePeriodSeconds: 30
      securityContext:
        # The image's user "deform".
        runAsUser: 10001
        runAsGroup: 10001
        runAsNonRoot: true
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: deform
      containers:
        - name: deform
          image: registry.example.com/deform:1   # built from the Dockerfile
          # The image sets DEFORM_HOST=0.0.0.0, DEFORM_PORT=8080,
          # DEFORM_DATA_DIR=/data (not used with a store) and DEFORM_WEB_DIR.
          env:
            # Sessions are kept in PostgreSQL: the URL, password included,
            # from the Secret above (or that of an external database).
            - name: DEFORM_STORE
              valueFrom:
                secretKeyRef:
                  name: deform-postgres
                  key: url
            - name: DEFORM_LOG_FORMAT
              value: json
            - name: DEFORM_THREADS
              value: "8"
            # Factorizations of the least recently used sessions are dropped
            # above this (they are rebuilt on their next deform): about three
            # quarters of the memory limit.
            - name: DEFORM_MEMORY_BUDGET_MB
              value: "3072"
            - name: DEFORM_API_KEY
              valueFrom:
                secretKeyRef:
                  name: deform-api-key
                  key: key
                  optional: true
          ports:
            - name: http
              containerPort: 8080
          startupProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 2
            failureThreshold: 60
          # Out of the ring quickly when it stops answering.
          readinessProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 2
            timeoutSeconds: 1
            failureThreshold: 2
          # Restarted only when it has stopped answering for a good while: a
          # restart costs every factorization it holds.
          livenessProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            preStop:
              # The pod is taken out of the Endpoints when it starts
              # terminating; the pause lets ingress-nginx stop sending to it
              # before SIGTERM closes its listener.
              exec:
                command: ["sleep", "5"]
          resources:
            # No CPU limit: a solve uses every core it is given, and CFS
            # throttling would show as drag latency.
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir: {}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: deform
spec:
  # Node drains move one replica (a third of the sessions) at a time.
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: deform
---
apiVersion: v1
kind: Service
metadata:
  name: deform
  labels:
    app.kubernetes.io/name: deform
spec:
  # ingress-nginx sends to the pods' own addresses (from the EndpointSlices),
  # which the hashing needs; do not set its service-upstream annotation,
  # which would send everything through this Service's virtual IP.
  type: ClusterIP
  selector:
    app.kubernetes.io/name: deform
  ports:
    - name: http
      port: 80
      targetPort: http
---
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: deform
  annotations:
    # $deform_session: the session id of /v1/shapes/<id>/... and of a weights
    # job /v1/jobs/<session id>-<n>, else the request id (http-snippet below).
    nginx.ingress.kubernetes.io/upstream-hash-by: "$deform_session"
    # The server's --max-body-mb default; ingress-nginx's own default is 1m.
    nginx.ingress.kubernetes.io/proxy-body-size: 256m
    nginx.ingress.kubernetes.io/proxy-connect-timeout: "2"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "60"
    nginx.ingress.kubernetes.io/proxy-read-timeout: "300"
    # Retries land on the same pod under consistent hashing (see the top);
    # kept for connections that fail on a pod that is still alive.
    nginx.ingress.kubernetes.io/proxy-next-upstream: "error timeout"
    nginx.ingress.kubernetes.io/proxy-next-upstream-tries: "2"
    nginx.ingress.kubernetes.io/proxy-next-upstream-timeout: "30"
spec:
  ingressClassName: nginx
  rules:
    - host: deform.example.com
      http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: deform
                port:
                  name: http
---
# The routing key, added to the http {} block of every ingress-nginx
# controller through its ConfigMap. This is the controller's own ConfigMap
# (its name and namespace depend on how it was installed: the Helm chart's
# default is shown); `kubectl apply` adds the key and leaves the others. With
# Helm, set controller.config.http-snippet to the same text instead.
apiVersion: v1
kind: ConfigMap
metadata:
  name: ingress-nginx-controller
  namespace: ingress-nginx
data:
  http-snippet: |
    map $uri $deform_session {
        "~^/v1/shapes/(?<deform_shape_id>[0-9a-f]{32})(?:/|$)" $deform_shape_id;
        "~^/v1/jobs/(?<deform_job_shape>[0-9a-f]{32})-"        $deform_job_shape;
        default                                                $request_id;
    }
