apiVersion: apps/v1
kind: Deployment
metadata:
  name: reachplan
spec:
  replicas: 2
  revisionHistoryLimit: 3
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/component: planner
  template:
    metadata:
      labels:
        app.kubernetes.io/component: planner
    spec:
      # preStop (10 s, while the Service stops sending) + the longest job
      # (REACHPLAN_JOB_TIMEOUT_S, 60 s) + 20 s to stop the workers.
      terminationGracePeriodSeconds: 90
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      initContainers:
        # The compiled kernels the image was built with, copied where the service may also
        # rewrite them (a node with another CPU recompiles them once): the root filesystem
        # stays read-only.
        - name: kernel-cache
          image: reachplan:0.1.0
          command: ["cp", "-a", "/opt/reachplan-cache/numba/.", "/cache/"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              cpu: 500m
              memory: 128Mi
          volumeMounts:
            - name: kernel-cache
              mountPath: /cache
      containers:
        - name: reachplan
          image: reachplan:0.1.0
          ports:
            - name: http
              containerPort: 8000
          envFrom:
            - configMapRef:
                name: reachplan-settings
          env:
            - name: REACHPLAN_HOST
              value: "0.0.0.0"
            - name: REACHPLAN_PORT
              value: "8000"
            - name: REACHPLAN_DATA_DIR
              value: /data
            - name: REACHPLAN_API_KEYS_FILE
              value: /run/secrets/reachplan/api-keys
            - name: NUMBA_CACHE_DIR
              value: /cache
          # Two workers of 2048 MB each (the ConfigMap) and the server process: one CPU per
          # worker, the memory limit their address-space limits plus 512 Mi.
          resources:
            requests:
              cpu: "2"
              memory: 3Gi
            limits:
              cpu: "2"
              memory: 4608Mi
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 10
            periodSeconds: 15
            timeoutSeconds: 5
            failureThreshold: 4
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 60
          lifecycle:
            preStop:
              # Keep serving while the endpoints controller takes the pod out of the
              # Service; SIGTERM then lets running jobs finish (the image's STOPSIGNAL).
              sleep:
                seconds: 10
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: robots
              mountPath: /data
            - name: api-keys
              mountPath: /run/secrets/reachplan
              readOnly: true
            - name: kernel-cache
              mountPath: /cache
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: robots
          persistentVolumeClaim:
            claimName: reachplan-robots
        - name: api-keys
          secret:
            secretName: reachplan-api-keys
            items:
              - key: api-keys
                path: api-keys
        - name: kernel-cache
          emptyDir:
            sizeLimit: 512Mi
        - name: tmp
          emptyDir:
            sizeLimit: 256Mi
