# rotation-service Deployment. The service is stateless (every request carries all its input and
# nothing is kept between requests), so replicas need no coordination: scale by adding pods.
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rotation-service
  labels:
    app.kubernetes.io/name: rotation-service
    app.kubernetes.io/component: api
spec:
  # The HorizontalPodAutoscaler (hpa.yaml) owns the replica count once it is running; 3 is the
  # count before it first acts.
  replicas: 3
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: rotation-service
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # Never go below the wanted count during a rollout: a new pod must be ready first.
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: rotation-service
        app.kubernetes.io/component: api
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      # ROTSVC_DRAIN (5 s, still serving with /readyz at 503) + ROTSVC_SHUTDOWN_GRACE (30 s, for
      # the requests in flight) + a margin: the kubelet never SIGKILLs a pod that is finishing.
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: rotation-service
        - maxSkew: 1
          topologyKey: topology.kubernetes.io/zone
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: rotation-service
      containers:
        - name: rotation-service
          # Built from the repository's Dockerfile; replace with your registry's name and tag.
          image: rotation-service:0.1.0
          imagePullPolicy: IfNotPresent
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
            # Prometheus text on its own port (ROTSVC_METRICS_BIND), not behind the Service.
            - name: metrics
              containerPort: 9090
              protocol: TCP
          env:
            - name: ROTSVC_BIND
              value: "0.0.0.0:8080"
            - name: ROTSVC_LOG_FORMAT
              value: "json"
            - name: ROTSVC_LOG
              value: "info"
            # 256 MiB, the service default: about a million quaternion pairs in one request.
            - name: ROTSVC_BODY_LIMIT
              value: "268435456"
            - name: ROTSVC_MAX_ITEMS
              value: "4000000"
            - name: ROTSVC_REQUEST_TIMEOUT_MS
              value: "120000"
            # Seconds a client may take to send the request head.
            - name: ROTSVC_HEADER_TIMEOUT
              value: "10"
            # Requests computed at once per pod; more are shed with 503 + Retry-After.
            - name: ROTSVC_CONCURRENCY_LIMIT
              value: "256"
            # The memory budget of in-flight /v1 requests follows the container's memory limit
            # (resources.limits.memory below): by default 0.6 of the cgroup's limit, read at
            # start; a request that does not fit waits ROTSVC_MEMORY_WAIT_MS, then gets 503 +
            # Retry-After, and one larger than the whole budget a 413. Size the limit for the
            # largest request's reservation divided by 0.6 (README "Memory budget" lists them):
            # a million-pair geodesic JSON request (171 MB) reserves 390 MB, so 2Gi admits three
            # at once. Set ROTSVC_MEMORY_BUDGET (e.g. "1.2GiB") to fix it instead.
            - name: ROTSVC_MEMORY_BUDGET_FRACTION
              value: "0.6"
            - name: ROTSVC_MEMORY_WAIT_MS
              value: "1000"
            # A slow sender holds its reservation at most this many seconds (408 after).
            - name: ROTSVC_BODY_READ_TIMEOUT
              value: "60"
            # On SIGTERM: keep serving for ROTSVC_DRAIN seconds with /readyz at 503 while the
            # pod leaves the Service's endpoints (and kube-proxy / ingress catch up), then stop
            # accepting and give in-flight requests ROTSVC_SHUTDOWN_GRACE seconds. The image
            # has no shell, so this replaces a `preStop: sleep` hook.
            - name: ROTSVC_DRAIN
              value: "5"
            - name: ROTSVC_SHUTDOWN_GRACE
              value: "30"
            - name: ROTSVC_METRICS_BIND
              value: "0.0.0.0:9090"
            - name: ROTSVC_BLOCKING_THRESHOLD
              value: "65536"
          # Measured: idle RSS is about 6 MiB; one 230 MiB request (1.5 M quaternion pairs, all
          # six metrics, a 160 MiB answer) peaks at about 350 MiB. The request covers one such
          # request; the limit about five at once.
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            runAsNonRoot: true
            capabilities:
              drop:
                - ALL
          # Startup is a bind and a listen; allow a slow node 30 s before liveness counts.
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 1
            failureThreshold: 30
            timeoutSeconds: 2
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 1
            successThreshold: 1
            timeoutSeconds: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            failureThreshold: 3
            # Generous: a pod busy with large requests answers health checks late, not never.
            timeoutSeconds: 5
